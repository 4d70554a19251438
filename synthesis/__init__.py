"""Stimulus synthesis: time-aligned phonemes -> MPEG-4 facial animation parameter tracks.

Pure numpy/scipy code, free of Flask and SQL. See ``synthesis/README.md`` for the model, the
parameter set, the shipped models and how to train on a motion-capture corpus.
"""

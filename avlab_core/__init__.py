"""avlab's pure core: what the web app, the analysis and the synthesis share.

- ``avlab_core.definition``: the experiment definition (schema, loading with line numbers,
  expansion, checks);
- ``avlab_core.design``: randomisation (plans; the search for constrained orders; counterbalancing);
- ``avlab_core.kinds``: the data side of each trial kind (what it accepts, stores, exports,
  simulates);
- ``avlab_core.export_contract``: the export's column names and order.

It imports neither Flask nor SQLAlchemy nor pandas (a test checks), so that each of these can be
used, and tested, on its own.
"""

"""Motion-capture input: marker files (Qualisys TSV, C3D), the head-fixed frame, FAP extraction."""

"""The applications on the library: running and sweeping scenarios for the CLI
(``service``, ``sweep/``), the tuner (``tune/``), the estimator comparison (``compare/``),
the paper's reproduction (``reproduce/``), the paper's case catalogue both of these read
(``cases``), the viewer, the model check, the generated scenario docs and the output
files. ``service`` sits above the others; the contract ``apps`` in pyproject.toml orders
them."""

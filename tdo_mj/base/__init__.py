"""The bottom layer: what every other layer stands on and that knows nothing of control —
errors a user sees (``errors``), the checks of a user's document (``schema``), files
written whole or not at all (``atomic``), the repository's paths, JSON and number
formatting, Ctrl-C handling, the machine's fingerprint (``provenance``), the one way a
figure is written (``figure``) and every default a user meets (``defaults``)."""

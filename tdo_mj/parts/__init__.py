"""What a loop is built from: the contracts of its four parts (``contracts``), the robots
(``robots/``: equations, parameters, hardware profiles), plants (``plants/``), sensors,
observers (``observers/``), controllers, reference models, and the registry that names
each kind a scenario can ask for (with a user's own parts, ``plugins``).  Imports only
:mod:`tdo_mj.base`."""

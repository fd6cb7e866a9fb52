# hostile (exit 2): a sweep whose base is itself
name: s
base: sweep-base-self.yaml
axes:
- path: sensor.seed
  values:
  - 0
  - 1

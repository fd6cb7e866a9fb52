# hostile (exit 2): a sweep whose base is itself
# error: base:
name: s
base: sweep-base-self.yaml
axes:
- path: sensor.seed
  values:
  - 0
  - 1

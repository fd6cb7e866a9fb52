# hostile: (the base of sweep-base-no-plant) a scenario without plant
name: x
duration: 1
variants: [{name: a, observer: {kind: oracle}}]

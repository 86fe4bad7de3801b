# Broken on purpose: An unclosed flow sequence: not YAML.
name: syntax-error
rooms:
  - {id: r0, min: [0, 0, max: [10, 10]}
starts:
  - {position: [5, 5]}

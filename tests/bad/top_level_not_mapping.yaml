# The document is a list, not a mapping.
# expect: tests/bad/top_level_not_mapping.yaml:3:1: (document): expected a mapping, got a list
- name: pendulum
- links: []

# Only comments: the YAML document is empty.
# expect: tests/bad/empty_file.yaml:1:1: (document): file is empty

# the document is a list, not a mapping
- name: corpus
- object: {}

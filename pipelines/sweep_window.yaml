name: sweep_window
description: The multi-frame window as a sweep; run it with `workbench ab pipelines/sweep_window.yaml --input DIR`.
extends: upper_body_multiframe.yaml
nodes:
  - id: pose
    params: {window: [1, 3, 7, 11]}

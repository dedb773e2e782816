name: upper_body_single_uniform
description: upper_body_single with uniform candidates on an 8-pixel grid.
extends: upper_body_single.yaml
nodes:
  - id: candidates
    plugin: candidates.uniform
    in: {image: source.image, faces: face.faces, blobs: skin.blobs}
    params: {step: 8}

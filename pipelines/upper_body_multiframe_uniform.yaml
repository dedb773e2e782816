name: upper_body_multiframe_uniform
description: >
  upper_body_multiframe with uniform candidates: every point of an 8-pixel grid over the arms'
  reach is a state of each elbow and wrist node (the comparison the paper leaves as future work).
extends: upper_body_multiframe.yaml
nodes:
  - id: candidates
    plugin: candidates.uniform
    in: {image: source.image, faces: face.faces, blobs: skin.blobs}
    params: {step: 8}

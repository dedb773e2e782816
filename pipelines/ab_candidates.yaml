name: ab_candidates
description: >
  Detected candidates (the paper's speed-up) against a uniform grid, both with multi-frame
  inference; the features upstream are computed once for both.
base: upper_body_multiframe.yaml
variants:
  detected: {}
  uniform:
    nodes:
      - id: candidates
        plugin: candidates.uniform
        in: {image: source.image, faces: face.faces, blobs: skin.blobs}
        params: {step: 8}

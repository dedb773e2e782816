name: ab_frames
description: >
  Single-frame against multi-frame (7-frame window) inference on the same detected candidates,
  which are computed once for both.
base: upper_body_multiframe.yaml
variants:
  single:
    nodes:
      - id: pose
        plugin: inference.single_frame
        in: {candidates: candidates.candidates, energy: motion.energy}
  multi: {}

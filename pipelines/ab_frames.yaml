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
        in: {candidates: candidates.candidates, energy: motion.energy, foreground: foreground.foreground}
        # a swapped plugin starts from its own defaults: the same calibrated evidence as the base
        params: {limb_width: 0.25, logistic_scale: 0.0197, logistic_offset: 0.1}
  multi: {}

name: upper_body_single
description: >
  Paper 000 with single-frame inference: the same features and detected candidates as
  upper_body_multiframe, but each frame's tree-shaped Markov network solved exactly on its own.
extends: upper_body_multiframe.yaml
nodes:
  - id: pose
    plugin: inference.single_frame
    in: {candidates: candidates.candidates, energy: motion.energy}

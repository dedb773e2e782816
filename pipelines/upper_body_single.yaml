name: upper_body_single
description: >
  Paper 000 with single-frame inference: the same features and detected candidates as
  upper_body_multiframe, but each frame's tree-shaped Markov network solved exactly on its own.
extends: upper_body_multiframe.yaml
nodes:
  - id: pose
    plugin: inference.single_frame
    in: {candidates: candidates.candidates, energy: motion.energy, foreground: foreground.foreground}
    # Eq. 5's C and offset and the limb width fitted to the training clips' candidate limbs
    # (`workbench train priors --calibrate`; see plugins/inference/priors/front.npz's header).
    params: {limb_width: 0.25, logistic_scale: 0.0197, logistic_offset: 0.1}

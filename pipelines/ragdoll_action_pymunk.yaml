name: ragdoll_action_pymunk
description: >
  Paper 001 on a rendered clip: a simulated part detector turns the truth 2D joints into noisy
  body-part hints; a planar pymunk ragdoll (same parts and limits) per person is pulled toward their camera rays and
  its nearest motion-capture pose labels the action (the paper's label set: stand, walk, run);
  an HMM filters the labels over time.
inputs:
  truth: a rendered dataset folder (workbench dataset render ... --out DIR; pass --input DIR)
nodes:
  - id: truth
    plugin: dataset.truth
    params: {path: "${input.truth}"}
  - id: hints
    plugin: hints.simulated
    in: {pose: truth.pose2d}
    # Knees, elbows and shoulders as well as the paper's head, hands, feet and torso: without
    # them a limb's bend and the trunk's heading are unconstrained, and the ragdoll's legs
    # barely swing (see notes/paper001.md).
    params:
      seed: 0
      parts: [head, torso, hand_l, hand_r, foot_l, foot_r, shoulder_l, shoulder_r,
              elbow_l, elbow_r, knee_l, knee_r]
  - id: ragdoll
    plugin: ragdoll.pymunk
    in: {hints: hints.hints, camera: truth.camera}
    params: {actions: [stand, walk, run]}
  - id: labels
    plugin: action.hmm
    in: {action: ragdoll.action}
record:
  channels: ["/hints/*", "/ragdoll/*", "/labels/*"]

name: upper_body_multiframe
description: >
  Paper 000 (Gao & Shi): motion energy, a tracked face and a skin model fitted to it; detected
  candidates for elbows and wrists, skin-blob hands as the wrists' evidence; a still camera's
  foreground as the evidence of arms that do not move; a 7-frame Markov network with temporal links solved by loopy
  belief propagation under each view's learned priors; shoulders refined from motion; 3D by
  Taylor's orthographic recovery.
inputs:
  video: a video file, or a rendered dataset folder (video.mp4 + truth.mcap)
nodes:
  - id: source
    plugin: video.file
    params: {path: "${input.video}"}
  - id: motion
    plugin: features.motion_energy
    in: {image: source.image}
    # E_τ centred on each frame, not ending at it: a moving arm's evidence then lies where the arm
    # is, not (τ − 1)/2 frames behind (training clips, multi-frame FER 0.643 → 0.627).
    params: {align: centre}
  # A still camera's background: on a moving camera, drop `foreground` from pose's inputs.
  - id: foreground
    plugin: features.foreground
    in: {image: source.image}
  - id: face
    plugin: features.face
    in: {image: source.image}
  - id: skin
    plugin: features.skin
    in: {image: source.image, faces: face.faces}
  - id: candidates
    plugin: candidates.detected
    in: {faces: face.faces, energy: motion.energy, blobs: skin.blobs}
  - id: pose
    plugin: inference.multi_frame
    in: {candidates: candidates.candidates, energy: motion.energy, foreground: foreground.foreground}
    # Eq. 5's C and offset and the limb width fitted to the training clips' candidate limbs
    # (`workbench train priors --calibrate`; see plugins/inference/priors/front.npz's header).
    params: {limb_width: 0.25, logistic_scale: 0.0197, logistic_offset: 0.1}
  - id: arms
    plugin: candidates.refine_shoulders
    in: {pose2d: pose.pose2d, energy: motion.energy}
  - id: lift
    plugin: lift.taylor
    in: {pose2d: arms.pose2d}
  - id: overlay
    plugin: features.overlay
    in: {faces: face.faces, blobs: skin.blobs, candidates: candidates.candidates}

name: features_overlay
description: >
  Paper 000's features and detected candidates with their overlays; record it and write PNGs of
  what was found with `workbench features overlays RUN.mcap --out DIR`.
inputs:
  video: a video file, or a rendered dataset folder
nodes:
  - {id: source, plugin: video.file, params: {path: "${input.video}"}}
  - {id: motion, plugin: features.motion_energy, in: {image: source.image}}
  - {id: face, plugin: features.face, in: {image: source.image}}
  - {id: skin, plugin: features.skin, in: {image: source.image, faces: face.faces}}
  - {id: candidates, plugin: candidates.detected, in: {faces: face.faces, energy: motion.energy, blobs: skin.blobs}}
  - {id: overlay, plugin: features.overlay, in: {faces: face.faces, blobs: skin.blobs, candidates: candidates.candidates}}

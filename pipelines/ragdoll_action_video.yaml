name: ragdoll_action_video
description: >
  Paper 001 on real video: W4-style silhouettes give body-part hints (head, torso, hands, feet),
  tracking by detection gives each person an id, a 17-body pybullet ragdoll per track is pulled
  toward the rays of an assumed upright camera, its nearest motion-capture pose labels the action
  (stand, walk, run), and an HMM filters the labels over time.
inputs:
  video: a video file or image folder (pass --input PATH)
nodes:
  - id: frames
    plugin: video.file
    # The shared pedestrian clip is 1280x720 at 50 fps; half size keeps the silhouettes cheap.
    params: {path: "${input.video}", size: 640x360, stop: 150}
  - id: parts
    plugin: hints.silhouette
    in: {image: frames.image}
    # In the first frame's pixels: the hand-held camera's shake would read as the people's travel.
    params: {stabilised: true}
  - id: tracks
    plugin: hints.track
    in: {hints: parts.hints}
  - id: ragdoll
    plugin: ragdoll.pybullet
    in: {hints: tracks.hints}
    # hint_noise_px: the silhouette hints' scatter about a 0.3 s quadratic through each track's
    # part, measured 4.7–5.5 px. sight_scale twice the default: with an assumed focal length the
    # depths, and so the angular sizes the depth travel is discounted by, are themselves a guess
    # (notes/paper001.md, 2026-12-14).
    params: {actions: [stand, walk, run], fps: 50, image_width: 640, image_height: 360, hint_noise_px: 5,
             sight_scale: 0.14}
  - id: labels
    plugin: action.hmm
    in: {action: ragdoll.action}
record:
  channels: ["/tracks/*", "/ragdoll/*", "/labels/*"]

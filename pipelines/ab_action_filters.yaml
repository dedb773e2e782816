name: ab_action_filters
description: >
  The ragdoll's per-frame labels filtered three ways, on the same ragdoll run: the causal HMM
  (online, the paper's "online filter"), the same HMM decoded over a centred 25-frame window
  (half a second late, can correct a label from the frames after it), and a sliding majority vote.
base: ragdoll_action.yaml
variants:
  causal: {}
  window:
    nodes:
      - id: labels
        plugin: action.hmm_window
        in: {action: ragdoll.action}
        params: {size: 25, align: centre}
  vote:
    nodes:
      - id: labels
        plugin: action.vote
        in: {action: ragdoll.action}

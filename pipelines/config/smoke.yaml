# Finishes in a few minutes on 2 cores; CI runs it.
out: out/smoke
scenes: {count: 3, split: [1, 1, 1], seed: 7, style: apartment}
episodes: {per_scene: 2, seed: 0}
label: {trials: {train: 2, val: 1}, save_prob: 0.2, seed: 0, max_steps: 150}
train: {epochs: 1, batch_size: 4}
dagger: {trials: {train: 1, val: 1}, seed: 1, epochs: 1, lr: 1.0e-4}  # one LSP-trial round, fine-tuned
tune: {episodes_per_scene: 2, seed: 1, oracle_map: true, ps_bias: [1, 2]}  # two candidates on the val scene
eval: {workers: 1, limit: 2}
runs:
  optimistic-built: {planner: optimistic, oracle_map: false}
  optimistic-oracle: {planner: optimistic, oracle_map: true}
  lsp-built: {planner: lsp, oracle_map: false}
  lsp-oracle: {planner: lsp, oracle_map: true}
  known: {planner: known, oracle_map: true}
  lsp-true-ps: {planner: lsp-truth, oracle_map: false, truth: [ps]}  # true P_S, the model's R_S / R_E

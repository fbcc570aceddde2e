# The paper's 61 / 11 / 18 split at the scale one 2-core machine runs in about an hour and a half:
# fewer trials per training scene and fewer test episodes than `paper`, on the small generated
# apartments and offices (results/table1.* and navkit/data/model-apartments-offices.pt came
# from `paper` with these buildings; see README, "Results").
out: out/local
scenes: {count: 90, split: [61, 11, 18], seed: 0, style: mixed}
episodes: {per_scene: 4, seed: 0}
label: {trials: {train: 5, val: 3}, save_prob: 0.2, seed: 0, max_steps: 500}
train: {epochs: 4, batch_size: 8}  # lr 1e-3 for two epochs, 1e-4 for two (x0.1 every 2); samples augmented
eval: {workers: 2}
runs:
  optimistic-built: {planner: optimistic, oracle_map: false}
  optimistic-oracle: {planner: optimistic, oracle_map: true}
  lsp-built: {planner: lsp, oracle_map: false}
  lsp-oracle: {planner: lsp, oracle_map: true}
  known: {planner: known, oracle_map: true}
  # Diagnostic: LSP with ground-truth frontier properties (what a perfect model would give).
  lsp-truth-built: {planner: lsp-truth, oracle_map: false}
  lsp-truth-oracle: {planner: lsp-truth, oracle_map: true}

# What `make demo` runs: a small but complete benchmark (about 20 minutes on 2 cores, set-up included).
out: out/demo
scenes: {count: 8, split: [5, 1, 2], seed: 1, style: mixed}
episodes: {per_scene: 6, seed: 0}
label: {trials: {train: 12, val: 4}, save_prob: 0.2, seed: 0, max_steps: 300}
train: {epochs: 6, batch_size: 8}
eval: {workers: 2}
runs:
  optimistic-built: {planner: optimistic, oracle_map: false}
  optimistic-oracle: {planner: optimistic, oracle_map: true}
  lsp-built: {planner: lsp, oracle_map: false}
  lsp-oracle: {planner: lsp, oracle_map: true}
  known: {planner: known, oracle_map: true}

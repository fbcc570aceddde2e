# What `make demo` runs: a small but complete benchmark, about 20 minutes on 2 cores. Its own
# model is trained on about a thousand samples, far too few to beat optimism (the shipped model
# saw 38,300 generated samples, then 14,001 from real floors and generated homes and campus
# floors); the two rows marked "shipped model" run the model navkit ships on the same episodes,
# so the table shows both what the pipeline does and what a full-scale model does.
out: out/demo
scenes: {count: 8, split: [5, 1, 2], seed: 3, style: mixed}   # test split: one apartment, one office
episodes: {per_scene: 6, seed: 0}
label: {trials: {train: 10, val: 4}, save_prob: 0.2, seed: 0, max_steps: 300}
train: {epochs: 4, batch_size: 8}
eval: {workers: 2}
runs:
  optimistic-built: {planner: optimistic, oracle_map: false}
  optimistic-oracle: {planner: optimistic, oracle_map: true}
  lsp-built: {planner: lsp, oracle_map: false}
  lsp-oracle: {planner: lsp, oracle_map: true}
  lsp-shipped-built: {planner: lsp, oracle_map: false, model: shipped, name: "LSP-UNet, shipped model"}
  lsp-shipped-oracle: {planner: lsp, oracle_map: true, model: shipped, name: "LSP-UNet*, shipped model"}
  known: {planner: known, oracle_map: true}

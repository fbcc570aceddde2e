# The paper's scale: 61 / 11 / 18 scenes, at least 20 test episodes per test scene, on the
# benchmark buildings: generated homes and university floors, alternating (style home-campus).
# results/table1.* and the model the default one was fine-tuned from
# (navkit/data/model-apartments-offices.pt) came from this configuration with style: mixed
# (apartments and offices, before the large styles existed); pass
#   --config 'scenes={count: 90, split: [61, 11, 18], seed: 0, style: mixed}'
# to reproduce them. On this project's 2-core machine that run took: labels 1 h 42 min (-c 2),
# training about 45 min an epoch, the seven evals over 360 episodes about 1.5 h, the true-P_S
# diagnostic 44 min. Campus floors hold 5 to 15 times the free area of those buildings, so
# expect many times that here (a cluster profile is the way: pipelines/profiles/slurm).
# Every step resumes after an interruption.
out: out/paper
scenes: {count: 90, split: [61, 11, 18], seed: 0, style: home-campus}
episodes: {per_scene: 20, seed: 0}
label: {trials: {train: 30, val: 10}, save_prob: 0.2, seed: 0, max_steps: 500}  # 38,300 + 2,309 val samples with style: mixed
train: {epochs: 4, batch_size: 8}  # the local schedule: lr 1e-3 for two epochs, 1e-4 for two; 5.3x its steps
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
  # Diagnostic: true P_S with the model's R_S and R_E (which of the model's estimates costs LSP most).
  lsp-true-ps-built: {planner: lsp-truth, oracle_map: false, truth: [ps]}

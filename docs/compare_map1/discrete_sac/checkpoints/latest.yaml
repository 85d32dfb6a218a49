step: 6000
train_seconds: 62.3
pretrain_loss: 7.971288141561672e-05
best_step: 6000
best_coverage_pct: 100.0
best_return: 169.7000048160553

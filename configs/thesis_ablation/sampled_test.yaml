# §6.3.2.1 ablation: the text preset's models tested with sampled actions, as mainRexRov.py tests (is_training False: policy_net.get_action samples).
# Tests text's training (study.py trains it once): each action a draw of the squashed Gaussian; the env adds the
# training's actuator noise to every command, whoever sends it, at test as in training.
train_from: text
test_models: [600, 1300]
thesis: {section: "6.3.2.1", tables: {600: "6.2", 1300: "6.3"}, run_length: 2700, curve: "6.3.2.1"}
evaluate: {stochastic: true}

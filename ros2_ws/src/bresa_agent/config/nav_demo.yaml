# `make demo`: the paper's navigation settings (nav.yaml) with fewer episodes, so that both methods
# train two seeds each in about ten minutes on two cores. The full study is 120 episodes x 12 seeds.
episodes: 20

# DDPG as sfujim/TD3's "OurDDPG" (the re-tuned DDPG of the TD3 paper), a Table 2 baseline (paper D.5):
# TD3's code with one critic, no target smoothing and an actor update every step. Every other
# default is algo/td3.yaml's, which are sfujim's (lr 3e-4, tau 0.005, batch 256, 25000 random steps).
defaults:
  - td3@_here_
  - _self_
name: ddpg
critics: 1               # one critic (OurDDPG)
policy_noise: 0.0        # no target policy smoothing (OurDDPG)
noise_clip: 0.0
policy_delay: 1          # actor and targets updated at every step (OurDDPG)

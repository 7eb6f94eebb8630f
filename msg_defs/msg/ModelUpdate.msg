# A transition the model node has applied, published on `model_update`.
std_msgs/Header header
uint64 sequence          # transitions applied so far, this one included (= transition.step + 1)
Transition transition

"""The push data engine: the branching collector, its dataset in git (states and outcomes), every push relabelled for every object, and the loader that regenerates observations into TensorDicts."""

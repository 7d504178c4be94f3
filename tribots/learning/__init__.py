"""Learning the intercept: Q-learning on the batch simulator, training runs, the paper's
experiments, and learned policies as batch policies for the scorer."""

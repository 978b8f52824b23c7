"""MuJoCo model of the STAR robot and its tasks, and a node that publishes the real robot's topics and obeys its commands."""

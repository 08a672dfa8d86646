"""cassie_dash: Cassie running gaits and the 100 m dash in MuJoCo."""

"""PettingZoo environments of secmarl."""

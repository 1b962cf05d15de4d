"""The `modelfree` command, installed by this wheel as an executable; `python -m modelfree` runs it."""

"""The tot-bench command: closed form against numeric optimum, accuracy, speed, figures."""

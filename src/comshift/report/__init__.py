"""The reproduction report: re-run the paper's analyses and experiments, write MD and HTML."""

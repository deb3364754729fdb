from mocapnet_total.cli import run

run()

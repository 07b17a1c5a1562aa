from jaxnav.bag.cli import run

run()

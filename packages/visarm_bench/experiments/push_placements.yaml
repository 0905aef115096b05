description: the push protocol (5 pushes) from seeded random camera placements, live graph
runner: contact.run_push_placements
args: {placements: 5, seed: 7000}

description: contact detection on the live graph (push protocol seeds, brake); detection, latency, false positives
runner: contact.run_contact_bench

"""What the package writes and shows: the rules for every output file
(:mod:`.outputs`) and progress bars and messages (:mod:`.progress`)."""

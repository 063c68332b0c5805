"""All communication between ranks: slabs, halo exchange (MPI neighbours and periodic images
alike), migration and reductions. The communicator is always passed explicitly."""

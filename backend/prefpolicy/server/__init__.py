"""What running the server needs beside the app: worker processes on their own sockets
(:mod:`.workers`), one BLAS thread each (:mod:`.threads`), and freed memory kept for the
next arrays (:mod:`.allocator`)."""

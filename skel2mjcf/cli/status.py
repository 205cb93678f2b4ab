"""Exit statuses of every ``skel2mjcf`` command, in one place.

0 success; 1 some items of a batch failed (the others are written); 2 bad input (one line
on stderr, nothing written); 3 a command that renders found no OpenGL backend; 128 + N
stopped by signal N (130 Ctrl-C, 143 SIGTERM; 141 a closed stdout, as if by SIGPIPE).
"""

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_NO_GL = 3
EXIT_BROKEN_PIPE = 128 + 13

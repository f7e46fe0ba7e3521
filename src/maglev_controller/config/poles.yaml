# Default requested poles, continuous time [rad/s]; the design maps them to z = exp(s*T).
# Write a real pole as a number, a complex one as "re+imj" (quoted) or [re, im]; give
# both members of a conjugate pair. With two inputs (two outputs for the observer) a pole
# may repeat at most twice.
#
# Each pole is given twice: once for the lateral mode, once for the yaw mode. That makes
# the placed gains symmetric between the axes (the eigenstructure of two identical SISO
# loops) instead of one of the many asymmetric solutions of a MIMO placement.
#
# controller: the 8 poles of the paper's model (Δi, ẏ, q, y). The slow real pair sets how
#   fast the current returns to zero after a load change (zero-power convergence); the
#   complex pairs the lateral/yaw transients; the fast real pair the current loops.
# delay: the two poles of the one-sample command delay state.
# observer: the 4 poles of the mechanical observer (ẏ, y), faster than the loop.
controller: ["-45+35j", "-45-35j", "-45+35j", "-45-35j", -250, -250, -5, -5]
delay: [-1500, -1500]
observer: ["-250+150j", "-250-150j", "-250+150j", "-250-150j"]

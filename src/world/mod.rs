//! The world on the CPU (equations.md section 6): arm, eye, oscillators and
//! objects. It talks to an engine through two narrow doors: input areas it
//! writes, and the sender area it reads.

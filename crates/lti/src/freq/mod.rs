//! Frequency response: G(jω) or G(e^{jωdt}) through a Hessenberg reduction of A, magnitude and unwrapped phase, DC normalisation, resonant peaks.

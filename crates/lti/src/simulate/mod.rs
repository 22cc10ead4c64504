//! Time simulation (lsim): discrete models directly, continuous models through their exact ZOH discretisation.

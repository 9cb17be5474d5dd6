"""Design: parameters of stiffness and mass, load sensitivities (`LoadsProblem`) and gradient-based wing
sizing."""

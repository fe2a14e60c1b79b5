"""Physical components: pure functions of CasADi symbols (SX or MX) and Model builders."""

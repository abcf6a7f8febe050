"""The control laws: path following, the elastic law, each vehicle's controller, driver limits."""

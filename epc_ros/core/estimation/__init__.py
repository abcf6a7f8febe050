"""State estimation: wheel and glide-wheel odometry fusion."""

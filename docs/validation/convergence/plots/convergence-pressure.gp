set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-pressure.png'
set xlabel 'pressure (kPa)'
set ylabel 'height above the bed (m)'
set title 'convergence: pressure on row 1 at peak force'
plot 'convergence-pressure.dat' index 0 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.01 (t = 0.44 s)', 'convergence-pressure.dat' index 1 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.007 (t = 0.43 s)', 'convergence-pressure.dat' index 2 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.005 (t = 0.43 s)', 'convergence-pressure.dat' index 3 using 1:2 with linespoints title 'numerics.cfl=0.4 numerics.sound_speed=35 resolution.dx=0.01 (t = 0.44 s)', 'convergence-pressure.dat' index 4 using 1:2 with linespoints title 'numerics.cfl=0.3 numerics.sound_speed=35 resolution.dx=0.01 (t = 0.4401 s)', 'convergence-pressure.dat' index 5 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=25 resolution.dx=0.01 (t = 0.46 s)', 'convergence-pressure.dat' index 6 using 1:2 with linespoints title 'numerics.cfl=0.2 numerics.sound_speed=50 resolution.dx=0.01 (t = 0.43 s)'

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-pressure.png'
set xlabel 'pressure (kPa)'
set ylabel 'height above the bed (m)'
set title 'convergence-check-dams: pressure on row 1 at peak force'
plot 'convergence-check-dams-pressure.dat' index 0 using 1:2 with linespoints title 'resolution.dx=0.02 (t = 0.47 s)', 'convergence-check-dams-pressure.dat' index 1 using 1:2 with linespoints title 'resolution.dx=0.01 (t = 0.49 s)', 'convergence-check-dams-pressure.dat' index 2 using 1:2 with linespoints title 'resolution.dx=0.005 (t = 0.45 s)'

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'baffle-height-pressure.png'
set xlabel 'pressure (kPa)'
set ylabel 'height above the bed (m)'
set title 'baffle-height: pressure on row 1 at peak force'
plot 'baffle-height-pressure.dat' index 0 using 1:2 with linespoints title 'baffles.height=0.12 material.friction_angle=27.5 (t = 0.44 s)', 'baffle-height-pressure.dat' index 1 using 1:2 with linespoints title 'baffles.height=0.25 material.friction_angle=27.5 (t = 0.44 s)', 'baffle-height-pressure.dat' index 2 using 1:2 with linespoints title 'baffles.height=0.08 material.friction_angle=27.5 (t = 0.44 s)', 'baffle-height-pressure.dat' index 3 using 1:2 with linespoints title 'baffles.height=0.16 material.friction_angle=27.5 (t = 0.44 s)', 'baffle-height-pressure.dat' index 4 using 1:2 with linespoints title 'baffles.height=0.2 material.friction_angle=27.5 (t = 0.44 s)'

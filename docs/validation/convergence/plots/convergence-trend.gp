set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-trend.png'
set xlabel 'resolution.dx (m)'
set ylabel 'front position (m)'
set title 'convergence: front_position_m against resolution.dx'
plot 'convergence-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'cases'
set output 'convergence-force.png'
set ylabel 'peak force on one baffle or dam (N)'
set title 'convergence: peak force on one structure and the Eq. 34 band'
plot 'convergence-trend.dat' index 0 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (cases)', 'convergence-trend.dat' index 0 using 1:3:10:11 with yerrorlines title 'peak force (cases)'
set output 'convergence-volume.png'
set ylabel 'volume past the plane at the end (m3)'
set title 'convergence: volume past each flow plane'
plot 'convergence-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (cases)', 'convergence-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (cases)'
